"""Reference solutions of notebook 09 (the decrease of J* with the paper's terminal, and the Riccati terminal's tuning)."""

#: horizon-decrease: with Phi_N = Phi Assumption 1 fails, so the proof's bound fails at every step, but the long horizon
#: still makes J* fall at every step, by most of the stage cost.
HORIZON_DECREASE = "b"

#: terminal-tune: (kappa, N). N = 1 cannot keep the closed-loop cost near the long horizon's at any margin; with N = 2
#: the proof's bound needs kappa above about 0.5 and the cost allows up to about 1.3; 0.9 sits in the middle.
TERMINAL_TUNE = (0.9, 2.0)

SOLUTIONS = {"horizon-decrease": HORIZON_DECREASE, "terminal-tune": TERMINAL_TUNE}
