# make run: seed 000's experiments on the virtual rig, three controllers, five trials each
controllers: ["poly", "mpi", "mpi+pid"]
trials: 5
interactive: false      # the explorer cells draw their default view, no widgets
