from azeec.cli import run

run()
