"""Support-free partitioning, a system on top of the stages (beside fabrication): cuts a closed
model into parts that each print without support, guided by its curve skeleton
(``core.curve_skeleton``), checked on each part's own mesh (see docs/partition.md).

Takes vertices (n, 3) mm and faces (m, 3) of a closed surface and ``PartitionParams``; gives a
``Partition`` (closed parts, each with its print direction, the cut planes, the report).
``overhang`` measures support area, ``trim_bfs`` splits the skeleton into support-free subgraphs
(Monte Carlo), ``cuts`` chooses the planes between them, ``pieces`` and ``placement`` make and
orient the solids, ``connect`` puts connectors across the cuts, ``baselines`` the single-direction
and plain comparisons, ``partition`` the whole method, ``files`` the outputs, ``command`` the
``tessera partition`` subcommand.
"""
