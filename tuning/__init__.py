"""hapticsim.tuning: GA, m-PSO and Ziegler-Nichols tuning of the coupling gains.

The optimisers arrive with the tuning issue; this package already installs beside ``hapticsim``
so that scripts and tests can import it.
"""
