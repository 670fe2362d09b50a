"""Fault campaigns (``python -m supercav_cosim.campaign``): the file and its checks (``schema``), the cases'
values (``cases``), running and resuming them locally or on Dask (``runner``), each case's failure its own (an
error, a crash, a time-out: ``isolation``), the table ``cases.csv`` (``table``); ``summary.md`` with its figures is
:mod:`..reports.campaign_summary`'s."""
