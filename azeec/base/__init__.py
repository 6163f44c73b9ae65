"""What every stage stands on, and nothing above it: diagnostics (the one way a problem
reaches a user), safe reading of input files with their size and work budgets (limits),
atomic writing of outputs (output), where the shipped data lives (resources), the
authenticated on-disk cache of parsed shipped data (cache) and the data classes of what it
holds, whose __init__ is made on first use (records). Nothing here knows AZee.
"""
