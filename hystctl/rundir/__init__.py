"""A run folder: what is written, who owns it, how a run's rows reach it.

===========================  ==================================================================
:mod:`.folder`               data.csv in whole rows, meta.json, summary.csv
:mod:`.guards`               the checks before anything is written, the folder's owner
:mod:`.locks`                one writer per folder
:mod:`.claim`                a folder held for a command; an earlier result replaced or resumed
:mod:`.sink`                 one run's folder as the run engine's sink
===========================  ==================================================================
"""
