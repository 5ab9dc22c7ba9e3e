"""Stage 6, fabrication: a decomposition becomes numbered parts that fit the printer.

Takes a ``Decomposition`` (stage 5) and ``FabricateParams``; gives a ``Fabrication``.
``fabricate`` runs it: cut planes (``cuts``), connectors across the cuts (``connectors``,
checked by ``connector_checks``), assembly numbers along the shape (``labels``), where each
label goes (``label_spot``) and its geometry (``emboss``), and packing into build volumes
(``packing``, measured by ``packing_check``).
"""
