# make run: the notebook's own parameters (the bundled virtual-rig characterisation), in a batch
progress: false
