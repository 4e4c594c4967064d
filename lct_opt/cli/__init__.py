"""The ``lct-opt`` command line: parsing and printing only; every number comes from the library."""
