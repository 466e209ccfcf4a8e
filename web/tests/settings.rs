//! The persisted settings' shape: eframe stores [`Settings`] under its field names, so a
//! renamed or removed field would silently drop every user's saved choices, and a field
//! added later must not make older saved settings unreadable.

use rlsysid_web::state::{Settings, DEFAULT_HORIZONS};

#[test]
fn persisted_field_names_are_the_ones_users_have_saved() {
    let v = serde_json::to_value(Settings::default()).unwrap();
    let mut keys: Vec<&str> = v.as_object().unwrap().keys().map(String::as_str).collect();
    keys.sort_unstable();
    assert_eq!(keys, ["episode", "hidden", "horizons", "show_bands", "show_hold"]);
}

#[test]
fn settings_saved_without_the_later_toggles_still_load() {
    let s: Settings = serde_json::from_str(r#"{"episode":1,"horizons":[20,300],"hidden":["rootz"]}"#).unwrap();
    assert_eq!(s.episode, Some(1));
    assert_eq!(s.horizons, [20, 300]);
    assert!(s.hidden.contains("rootz"));
    assert!(s.show_hold && s.show_bands, "the toggles default to on");
    let empty: Settings = serde_json::from_str("{}").unwrap();
    assert_eq!(empty, Settings::default());
    assert_eq!(empty.horizons, DEFAULT_HORIZONS);
}
