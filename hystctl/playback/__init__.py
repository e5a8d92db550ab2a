"""Rigs that play files: a run's command exported as waveforms, the measured response taken back.

For rigs driven by a signal generator or a vendor's software rather than by a streaming
controller (``docs/rigs.md``; streaming rigs are :mod:`hystctl.rig`). Import the module you need:

=============================  =====================================================================
:mod:`~.export`                ``hystctl track --export``: a run's command recomputed and exported
:mod:`~.formats`               the waveform files: CSV, two columns, a Keysight ``.arb`` file
:mod:`~.response`              ``hystctl import``: a measured response aligned and scored as a run
:mod:`~.align`                 the lag between a measured record and the waveform that was played
=============================  =====================================================================
"""
