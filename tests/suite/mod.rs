mod cli;
mod common;
mod scaffold;
mod shared_data;
mod tdf_files;
