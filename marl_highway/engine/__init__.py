"""The compiled engine: whole highways stepped, scored, observed and learnt on in compiled code.

``highway`` is one highway's reset and step on its packed arrays: ``world.step_world``,
eq. (6), ``comms.window``'s direct delivery, the paper observations, what the batch and
the training runs call. ``batch`` steps B highways in one call; the ParallelEnv's step is
its B = 1 view (``batch.step_live``).
``tabular`` is the paper's learners on a packed Q-table, and ``training`` runs a whole
``RunSpec`` in one call, bit for bit the run the PettingZoo env gives
(``experiments.train.run`` picks it wherever it applies).
"""
