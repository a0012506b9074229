//! The page's own hooks (yew's `#[hook]`): the cue explorer's HRTF set, loaded once, and its
//! room — the renderer of the loaded set, kept until another set is loaded, and the room's cue
//! curves over the set, computed a direction per browser tick.

use std::cell::RefCell;
use std::rc::Rc;

use biseld::data::room::RoomRenderer;
use biseld::explore::{self, RoomSetting, RoomSweep};
use biseld::hrtf::HrirSet;
use wasm_bindgen_futures::JsFuture;
use yew::prelude::*;

/// Loads the HRIR set at `url` once into `set` (a failure goes to `error`).
#[hook]
pub fn use_hrtf_set(url: &'static str, set: &UseStateHandle<Option<Rc<HrirSet>>>, error: &UseStateHandle<String>) {
    let (set, error) = (set.clone(), error.clone());
    use_effect_with((), move |_| {
        wasm_bindgen_futures::spawn_local(async move {
            let loaded = crate::fetch_bytes(url).await.and_then(|b| explore::parse_hrtf(&b).map_err(|e| e.to_string()));
            match loaded {
                Ok(s) => set.set(Some(Rc::new(s))),
                Err(e) => error.set(format!("The HRTF set could not be loaded: {e}")),
            }
        });
        || ()
    });
}

/// The room renderer of the loaded set, built when the room is first switched on and kept
/// until another set is loaded (its noise bank takes a moment to build).
pub type RoomCache = Rc<RefCell<Option<(Rc<HrirSet>, Rc<Result<RoomRenderer, String>>)>>>;

/// The cached renderer for `set`, built if the cache holds another set's.
pub fn renderer_for(cache: &RoomCache, set: &Rc<HrirSet>) -> Rc<Result<RoomRenderer, String>> {
    if let Some((s, r)) = cache.borrow().as_ref() {
        if Rc::ptr_eq(s, set) {
            return r.clone();
        }
    }
    let r = Rc::new(explore::room_renderer(set).map_err(|e| e.to_string()));
    *cache.borrow_mut() = Some((set.clone(), r.clone()));
    r
}

/// The room's curves over the set (≈ 50 BRIRs) for `setting` while the room is on: one
/// direction per browser tick, so the page stays responsive; a newer setting abandons the
/// sweep under way. `None` until the sweep is done.
#[hook]
pub fn use_room_sweep(
    set: Option<Rc<HrirSet>>,
    on: bool,
    setting: RoomSetting,
    renderers: &RoomCache,
) -> UseStateHandle<Option<Rc<RoomSweep>>> {
    let sweep = use_state(|| None::<Rc<RoomSweep>>);
    let generation = use_mut_ref(|| 0u64);
    let (renderers, handle) = (renderers.clone(), sweep.clone());
    let deps = (set, on, setting.rt60_s.to_bits(), setting.distance_m.to_bits());
    use_effect_with(deps, move |(s, on, _, _)| {
        *generation.borrow_mut() += 1;
        let me = *generation.borrow();
        handle.set(None);
        if let (true, Some(s)) = (*on, s.clone()) {
            let generation = generation.clone();
            wasm_bindgen_futures::spawn_local(async move {
                next_tick().await;
                let renderer = renderer_for(&renderers, &s);
                let Ok(renderer) = renderer.as_ref() else { return };
                let mut acc = RoomSweep { setting, ..RoomSweep::default() };
                let mut scratch = renderer.scratch();
                for p in explore::sweep_points(&s) {
                    if *generation.borrow() != me {
                        return;
                    }
                    explore::sweep_step(renderer, &s, p, &mut scratch, &mut acc);
                    next_tick().await;
                }
                if *generation.borrow() == me {
                    handle.set(Some(Rc::new(acc)));
                }
            });
        }
        move || *generation.borrow_mut() += 1
    });
    sweep
}

/// Resolves on the browser's next timer tick (the room sweep yields between directions, so
/// the page stays responsive while it runs).
async fn next_tick() {
    let p = js_sys::Promise::new(&mut |resolve, _| {
        let queued = web_sys::window()
            .is_some_and(|w| w.set_timeout_with_callback_and_timeout_and_arguments_0(&resolve, 0).is_ok());
        if !queued {
            let _ = resolve.call0(&wasm_bindgen::JsValue::NULL);
        }
    });
    let _ = JsFuture::from(p).await;
}
