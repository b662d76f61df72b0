"""Design studies (`cell study`): sweeps and optimisation of scenario keys, evaluated as Ray tasks, resumable."""
