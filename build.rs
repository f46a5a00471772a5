include!("trainer/build.rs");
