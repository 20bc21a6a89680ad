# make run: the notebook's own parameters, run as a batch
interactive: false      # the explorer cells draw their default view, no widgets
