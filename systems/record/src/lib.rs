//! MCAP recording and reading of episodes (Foxglove conventions).
