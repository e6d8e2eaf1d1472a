"""Analysis of recorded runs: the thesis metrics (4.88)–(4.90), shape error, Lyapunov functions."""
