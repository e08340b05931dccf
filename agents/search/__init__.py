"""Policy search: the cross-entropy search of the tuned supervised law and the weaving planner's search."""
