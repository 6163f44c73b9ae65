from azeec.cli.app import run

run()
