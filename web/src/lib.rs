//! BiSELD web: the browser app. For now, the wasm glue that runs the core crate's BTFF on
//! an uploaded file (the Yew app and the model come with the browser issue).
