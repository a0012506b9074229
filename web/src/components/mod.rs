//! The page's components below the root ([`crate::app`]): the cue explorer, the operator view,
//! the VAM panel and the shared widgets (sphere, timeline, event list, BTFF sub-map, About).

pub mod explorer;
pub mod operator;
pub mod vam_view;
pub mod widgets;
