"""The co-simulation layer: a generic FMI 2.0 co-simulation master and the files other engines read.

``system`` (components and connections), ``fmi2`` (FMI status codes, checked in one place), ``master``
(the fmpy-driven master), ``timegrid`` (communication points), ``trajectory`` (the recorded table),
``ssp`` (SSP 1.0 archives and OSP configurations, written and read).  It imports nothing from ``model/``
or the application: it runs any FMUs, not only this project's.
"""
