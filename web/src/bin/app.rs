//! The browser app's entry point (trunk builds this binary).
fn main() {
    biseld_web::start();
}
