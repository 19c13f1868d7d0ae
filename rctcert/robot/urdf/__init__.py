"""The URDF file before pinocchio sees it: read, validated, then rewritten for the load.

pinocchio can crash, hang or accept nonsense on a bad file, so rctcert checks the file
itself first, with the standard library XML parser. The modules, in the order a file goes
through them:

* :mod:`~rctcert.robot.urdf.read` reads the file (:func:`~rctcert.robot.urdf.read.read_urdf`:
  size, encoding, strict XML, nesting depth);
* :mod:`~rctcert.robot.urdf.validate` checks the document (a named ``<robot>``, no xacro,
  unique names, the counts) and hands each element family to its module:
  :mod:`~rctcert.robot.urdf.joints`, :mod:`~rctcert.robot.urdf.tree` and
  :mod:`~rctcert.robot.urdf.links`, which read values through
  :mod:`~rctcert.robot.urdf.values`;
* :mod:`~rctcert.robot.urdf.info` holds the result, a
  :class:`~rctcert.robot.urdf.info.UrdfInfo`;
* :mod:`~rctcert.robot.urdf.normalize` writes the certified joint ranges into the text
  (:func:`~rctcert.robot.urdf.normalize.normalized_urdf`).

Import each name from its module; this package exports nothing itself.
"""
