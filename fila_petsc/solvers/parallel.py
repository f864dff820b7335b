"""Work items spread over the ranks of a communicator whose ranks all run the same solve: each rank
computes its share, every rank gets all results, and a failure anywhere fails everywhere alike, so
that the ranks' identical solves never part ways."""


def shared(comm, count, compute, failures=(ArithmeticError,)):
    """[compute(j) for j in range(count)], item j on rank j mod P, gathered on every rank. An exception
    of a type in `failures` on any rank is raised on every rank (that type, that message)."""
    if comm is None or comm.Get_size() == 1:
        return [compute(j) for j in range(count)]
    mine, failed = {}, None
    for j in range(comm.Get_rank(), count, comm.Get_size()):
        try:
            mine[j] = compute(j)
        except failures as err:
            failed = (type(err), str(err))
            break
    results, first = {}, None
    for part, fail in comm.allgather((mine, failed)):     # in rank order: the same failure everywhere
        results.update(part)
        first = first or fail
    if first is not None:
        raise first[0](first[1])
    return [results[j] for j in range(count)]
