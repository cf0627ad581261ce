"""`gaitctl serve`: a read-only local web page that watches the runs below a folder."""
