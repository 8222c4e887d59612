"""Judging policies: held-out episodes of any policy and their metrics (rollouts), the splits that keep
validation and test apart (splits), the classical planners compared against (planners), what they and the
networks read under noisy sensing (perception), the comparison over the suite (suite), one grid tuner for
every choice made on validation (tuning), the member of a run to play (selection), and pictures (video).
"""
