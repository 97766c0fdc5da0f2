from master.cli import entry

entry()
