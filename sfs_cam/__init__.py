"""The ``sfs-cam`` command line: parses arguments, calls the libraries, reports."""
