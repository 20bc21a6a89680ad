# make ui-check: notebook 02 on small grids (a 4 x 4 corner of seed 000's, a 3 x 3 held-out grid,
# one process), enough to explore and quick on a fresh machine
np_range: "4:28:8"
nd_range: "0:30:10"
jobs: 1
val_np_range: "2,8,31"
val_nd_range: "0,10,30"
interactive: true
