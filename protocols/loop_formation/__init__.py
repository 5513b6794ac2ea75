"""Loop formation: robots disperse and climb into a loop in role order."""
