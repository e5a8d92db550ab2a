"""The run engine: one run, and the ways of running many.

===========================  ==================================================================
:mod:`.run`                  one run into a sink (parts, pre-roll, learning, loop, score)
:mod:`.preroll`              the pre-roll before a run
:mod:`.learn`                a table controller's learning stage
:mod:`.score`                a run's score (tracking, prediction)
:mod:`.track`                a spec's runs into a run folder (``hystctl track``)
:mod:`.study`                a Monte-Carlo study (``variations:``)
:mod:`.backends`             where many tasks run: serial, joblib's pool, Dask
===========================  ==================================================================
"""
