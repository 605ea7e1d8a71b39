"""What both task trees share: the session Parallel around the human and the robot."""
import py_trees


def session(name, human_leaf, robot):
    """Human first, so the selector sees what the human did in the same tick."""
    return py_trees.composites.Parallel(name, policy=py_trees.common.ParallelPolicy.SuccessOnOne(),
                                        children=[human_leaf, robot])
