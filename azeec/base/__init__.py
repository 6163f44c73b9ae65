"""What every stage stands on, and nothing above it: diagnostics (the one way a problem
reaches a user), safe reading of input files with their size and work budgets (limits),
atomic writing of outputs (output), where the shipped data lives (resources) and the
authenticated on-disk cache of parsed shipped data (cache). Nothing here knows AZee.
"""
