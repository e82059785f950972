# Transfer function for the demo scene (phantom:N, uint8 0..255): the brain
# (51) as a translucent blue-gray, the small features (76) brighter, the
# skull (255) a faint white shell, the ventricles (0) clear.
# Columns: value alpha r g b (SCENE.md).
0    0     0    0    0
30   0     0.3  0.4  0.7
51   0.04  0.45 0.55 0.85
64   0.06  1    0.7  0.3
76   0.12  1    0.6  0.2
110  0.02  1    1    1
255  0.05  1    1    1
