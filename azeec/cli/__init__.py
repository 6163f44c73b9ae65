"""The command line: app parses arguments, runs a command (compile, check, plot, rules,
morphs, avatar-check, fmt, view) through azeec.compiler, renders diagnostics and maps
them to exit codes; plot draws a compile's curves with matplotlib.
"""
