"""The papers' error measures.

===========================  ==================================================================
:mod:`.tracking`             e_rms and e_m (DEA eqs. 6-7), absolute errors, the scored cycles
:mod:`.loops`                a hysteresis loop's length and width, cycle by cycle
===========================  ==================================================================
"""
