# make run: the notebook's own parameters (the full seed 000 grid: n_p 1..31 x n_d 0..30, two
# starts each, 1,922 fits), run as a batch
interactive: false      # the explorer cell draws its default view, no widgets
