# per-file options for this folder (see docs/objects.md)
bowl_mm.stl: {scale: 0.001, mass: 0.25, friction: 0.5, decompose: true, max_parts: 10}
pear.obj: {mass: 0.18, friction: 0.6}
