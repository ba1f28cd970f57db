//! What Grid2Op's `EpisodeData` (grid2op/Episode/EpisodeData.py) stores of an episode, for
//! one this simulator played: the flat vectors (`to_vect`) of the observations, the agent's
//! actions, the env's own modifications and the opponent's attacks ([`vect`]), in the layout
//! of the classes `config.py` names ([`classes`]); and the class descriptions
//! (`cls_to_dict`) and parameters `EpisodeData.from_disk` rebuilds them from ([`space`]).
//! Writing the files is the caller's job.

pub mod classes;
pub mod space;
pub mod vect;

pub use classes::{ConfigClasses, SpaceClass, Spaces};
