from vbi_cosim.cli import entry

entry()
