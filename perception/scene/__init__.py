"""Many views with camera poses → the scene route network → designed cables [CVF-DLO]_ §III-B,
§IV-D."""
