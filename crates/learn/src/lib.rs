//! MADDPG learners.
