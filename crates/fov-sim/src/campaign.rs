//! Monte-Carlo fault campaigns. Implementation pending.
