"""The clairvoyant optimum of each episode (``oracle``): least miss, then least propellant.

``eval.oracle.solver`` solves one episode (the method is in its docstring),
``eval.oracle.results`` reads and writes the results files ``eval/oracle_results/SUITE.json``,
``eval.oracle.cli`` is ``python -m eval.oracle``.
"""
