"""The sound core of the proof over q: intervals, the model, eigenvalue bounds, B&B.

Nothing here is wired into the command line or the certificate yet.
"""
