"""The compiled engine: whole highways stepped, scored, observed and learnt on in compiled code.

``highway`` is one highway's reset and step on its packed arrays (the same building
blocks as the ParallelEnv's step: ``world.step_world``, eq. (6), ``comms.window``'s direct
delivery, the paper observations). ``tabular`` is the paper's learners on a packed
Q-table, and ``training`` runs a whole ``RunSpec`` in one call, bit for bit the run the
PettingZoo env gives (``experiments.train.run`` picks it wherever it applies).
"""
