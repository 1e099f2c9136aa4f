"""A scene file as the lab loads it: the one way scripts, the command line,
sweeps, the gallery and the viewer load a scene.

    import mitsuba_phong
    scene = mitsuba_phong.load("sphere", spp=4, res=256)   # a path, or a bundled scene's name

:class:`SceneFile` reads and parses the file once and holds it as an XML
tree that Mitsuba then loads as it is (``mi.load_string``):

- ``$name`` is substituted from the ``-D`` values and the file's
  ``<default>`` elements; an undefined ``$name``, a ``-D`` the file does not use
  and an empty ``-D`` value are refused, and so is a ``-D`` name that is not
  ASCII letters, digits and '_' (not a digit first): the one rule, from
  Python and the command line alike;
- ``res`` keeps the image's aspect: where the file declares ``<default>`` elements
  for ``res`` and for ``width`` or ``height``, a ``res`` given without them
  scales them by the defaults' ratio (shininess: 768×256, ``res=128`` gives
  384×128);
- ``<include>`` elements are inlined, and file names are made absolute where the
  file exists (the naming file's folder first, then the working folder, as
  Mitsuba resolves them), so the tree loads from anywhere and a saved copy
  stands alone; what the files may make the lab read (bytes, includes) is
  bounded (:mod:`mitsuba_phong.scene.limits`), and an id given twice is
  refused at its file and line;
- a scene without an ``<integrator>`` gets Mitsuba's path tracer, noted;
- top-level shapes, emitters and sensors without an id get one
  (``shape_0``, …), so that traverse keys stay the same across reloads;
- a ``model`` puts that shading model on every BSDF of the scene (the BSDFs
  a shape or wrapper holds by reference too), a ``sampler`` that sampler in
  every sensor (keeping its count and seed): these and every other edit of
  the tree are :mod:`mitsuba_phong.scene.edits`, which the faces and the
  accuracy study reach through :class:`SceneFile`'s methods, by traverse
  key or by name, on a :meth:`SceneFile.copy` where the file's own tree
  must stay (the viewer's switches and saves, a study's settings);
- a sample count the sampler cannot take is rounded up here, as Mitsuba
  would round it with a warning, and noted (:mod:`mitsuba_phong.samplers`);
- before Mitsuba's loaders run, what they misreport or crash on is refused:
  film sizes and sample counts outside 1 … 2^31 − 1, broken OBJ and PLY files;
- after loading, the values the gate checks in Mitsuba's own plugins
  (:func:`mitsuba_phong.validate.check_scene`), every mesh's face indices,
  and what no integrator can render (the hemisphere under ``ptracer``);
  broken vertex normals are repaired (:attr:`SceneFile.repaired`), and what
  is allowed but likely not meant is noted (:attr:`SceneFile.notes`: a
  scene without an emitter renders black).

Every refusal is a ValueError of one line."""

from __future__ import annotations

from .file import SceneFile

__all__ = ["SceneFile"]
