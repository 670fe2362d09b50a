"""The vehicle loop: its description as data (``description``: the components and connections), its
configuration (``scenario``: TOML files validated against the blocks' declarations), the shipped files
(``catalog``), both engines behind one call (``simulation``; ``monolithic`` the blocks in this process), the
loop's FMUs (``fmus``) and its SSP/OSP system files (``system_files``)."""
