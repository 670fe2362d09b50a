"""Fault campaigns (``python -m supercav_cosim.campaign``): the file and its checks (``schema``), the cases'
values (``cases``), running and resuming them locally or on Dask (``runner``), the table ``cases.csv``
(``table``) and ``summary.md`` with its figures (``summary``)."""
