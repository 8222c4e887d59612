"""Judging policies: held-out episodes of any policy and their metrics (rollouts), the splits that keep
validation and test apart (splits), the classical planners compared against (planners) and the tracker
they read under noisy sensing (tracking), and pictures of episodes (video).
"""
