"""The surface layer: triangle meshes of the membrane, their geometry and curvature, the
Helfrich energy and bending force, equilibrium shapes, mesh quality and export (imports
nothing from the layers above)."""
