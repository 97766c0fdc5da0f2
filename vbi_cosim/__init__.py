"""The application of vbi-cosim: the ``vbi-cosim`` command (cli.py, args.py), scenario files
(scenario_file.py), speed sweeps (sweep.py), the paper's reproduction (reproduce.py) and its
figures (figures.py), all over the co-simulation core in master/."""
