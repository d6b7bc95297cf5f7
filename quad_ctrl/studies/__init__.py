"""Studies over many runs or of one vehicle: sweeps, the bench, acceptance checks, authority.

=======================================  ========================================================
:mod:`quad_ctrl.studies.sweep`           Monte Carlo and grid sweeps, batched, resumable
                                         (also ``quad_ctrl.sweep``)
:mod:`quad_ctrl.studies.bench`           ``quad-ctrl bench``: the loop against bare ``mj_step``
                                         (also ``quad_ctrl.bench``)
:mod:`quad_ctrl.studies.acceptance`      a scenario's ``[acceptance]`` criteria against a run
                                         (also ``quad_ctrl.acceptance``)
:mod:`quad_ctrl.studies.authority`       torque authority of a vehicle against its disturbances
                                         (also ``quad_ctrl.authority``)
:mod:`quad_ctrl.studies.analysis`        ``quad-ctrl analyze``: L2 gain, region of attraction, HJI
                                         (also ``quad_ctrl.analysis``)
=======================================  ========================================================

Nothing is imported here: each study pulls in only what it needs.
"""
