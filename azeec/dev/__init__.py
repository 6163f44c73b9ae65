"""Developer tools, not used by any command: inspect reads a written .glb back into
numbers for tests, render draws the avatar with a pose on the CPU for the contact sheets
(tools/sheet.py, tools/avatar/sheet.py).
"""
