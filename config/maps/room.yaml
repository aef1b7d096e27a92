# Nav2 map_server map (what map_saver writes): a 20 x 10 m room, walls 0.2 m thick
# around [0, 20] x [0, 10], an internal wall at x = 10 (0.2 m thick) with a 1.5 m gap
# at y = 4.25 .. 5.75, unknown (grey) outside. 420 x 220 cells at 0.05 m; the
# lower-left corner of the image is at (-0.5, -0.5). Pixels: 254 free, 0 occupied,
# 205 unknown. Used by map_room.yaml.
image: room.pgm
mode: trinary
resolution: 0.05
origin: [-0.5, -0.5, 0.0]
negate: 0
occupied_thresh: 0.65
free_thresh: 0.196
