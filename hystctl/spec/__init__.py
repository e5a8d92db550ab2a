"""Experiment specs: what to run, validated before anything runs.

===========================  ==================================================================
:mod:`.load`                 YAML in (line numbers kept), validated runs out: ``load_spec``
:mod:`.schema`               the pydantic classes of every section, and the expanded runs
:mod:`.expand`               a sweep expanded into runs: run ids, seeds, the product of lists
:mod:`.checks`               the checks before anything runs: kinds, sampling, limits, units
:mod:`.sizing`               a spec sized from its numbers alone (:mod:`hystctl.resources`)
:mod:`.builders`             the parts from spec data: plants, signals, models, controllers
:mod:`.recordings`           measured data in a spec: recorded signals, replay plants
:mod:`.variations`           ``variations:``: plant parameters drawn for a Monte-Carlo study
:mod:`.distributions`        the distributions they are drawn from: DISTRIBUTIONS
===========================  ==================================================================
"""
