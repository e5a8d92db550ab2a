"""Files a user brings: measured data (text, MATLAB, HDF5, npz), recordings, model files, YAML.

Below the spec on purpose: a spec attaches recordings and reads model files, so both must be
importable without it (``docs/architecture.md``). Import the module you need:

=============================  =====================================================================
:mod:`~.datafile`              ``read_table``, ``write_table``: a data file in, a validated table
:mod:`~.text`                  CSV/TSV tables: delimiter, decimal comma, header, line numbers
:mod:`~.binary`                MATLAB ``.mat`` (v4-v7.3), HDF5, ``.npz``: variables by name
:mod:`~.dspace`                dSPACE ControlDesk captures inside a ``.mat`` file: signals by block
:mod:`~.source`                opening a data file: the open errors, pipes spooled to a file
:mod:`~.recording`             a recording's columns on a uniform time axis, read once per process
:mod:`~.modelfile`             model files: YAML in, a validated model out, and back
:mod:`~.yamlio`                safe YAML with source positions; validation errors as ``file:line``
=============================  =====================================================================
"""
