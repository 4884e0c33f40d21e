"""Parameter sweeps over reflector layouts (issue 6).

``spec`` reads and validates a sweep YAML file (the one place), ``variants`` turns a parameter
point into a World through the world loader, ``params`` expands a spec into runs with stable
hashes, ``static`` is the fast static evaluation, ``runner`` executes one run inside a worker,
``executor`` drives a local process pool or Ray, ``store`` keeps results in SQLite and
``report`` ranks layouts and draws the plots.
"""
